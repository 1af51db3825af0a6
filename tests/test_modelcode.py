"""The simulator's compiled model code: same numbers as uncompiled, cache and fallbacks."""

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from atvsteer.dynamics import build_model, codegen, modelcode, vehicle_from_preset
from atvsteer.dynamics.programs import track_ramp
from atvsteer.dynamics.simulate import simulate


def _model():
    """A fresh model (its own integrator cache), the coupled scale model."""
    return build_model(vehicle_from_preset("scale_model", "coupled"))


def _program(model):
    return track_ramp(model, 0.2, 1.18, 2.0)


def _libraries(cache: Path) -> list[Path]:
    return sorted(cache.glob(f"{modelcode.PREFIX}_*{codegen.OPT_LEVEL}.so"))


@pytest.fixture(autouse=True, scope="module")
def _background_builds_on():
    """The tests here are of the background builds, which the session turns off."""
    old = os.environ.pop(codegen.BACKGROUND_ENV, None)
    yield
    if old is not None:
        os.environ[codegen.BACKGROUND_ENV] = old


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A private cache, filled by a first run's background build of one structure."""
    cache = tmp_path_factory.mktemp("sim_cache")
    old = os.environ.get(codegen.CACHE_ENV)
    os.environ[codegen.CACHE_ENV] = str(cache)
    model = _model()
    first = simulate(model, _program(model), 3.0, 0.05)
    t0 = time.time()
    while not _libraries(cache):
        assert time.time() - t0 < 300, "the background build left no library"
        time.sleep(0.2)
    yield cache, model, first
    if old is None:
        os.environ.pop(codegen.CACHE_ENV, None)
    else:
        os.environ[codegen.CACHE_ENV] = old


def test_first_run_is_uncompiled_and_starts_one_build(built):
    cache, _, first = built
    assert first.success
    assert first.stats["model_code"] == modelcode.BUILDING
    assert len(_libraries(cache)) == 1
    assert not list(cache.glob(".*.building"))  # the marker is gone once it is built


def test_compiled_run_equals_uncompiled_to_the_last_bit(built):
    _, model, _ = built
    prog = _program(model)
    compiled = simulate(model, prog, 3.0, 0.05)
    assert compiled.stats["model_code"] == modelcode.COMPILED
    plain = simulate(_model(), prog, 3.0, 0.05, compile=False)
    assert plain.stats["model_code"] == modelcode.OFF
    assert compiled.names == plain.names
    for name in plain.names:
        np.testing.assert_array_equal(compiled[name], plain[name], err_msg=name)


def test_other_parameter_values_reuse_the_library(built):
    cache, _, _ = built
    model = _model()
    p = model.p_value().copy()
    p[model.param_names.index("terrain.mu0")] *= 0.8
    before = _libraries(cache)
    res = simulate(model, _program(model), 3.0, 0.05, p=p)
    assert res.stats["model_code"] == modelcode.COMPILED
    assert _libraries(cache) == before
    assert not list(cache.glob(".*.building"))


def test_library_survives_a_process_restart(built):
    cache, _, _ = built
    script = ("from atvsteer.dynamics import build_model, vehicle_from_preset\n"
              "from atvsteer.dynamics.programs import track_ramp\n"
              "from atvsteer.dynamics.simulate import simulate\n"
              "m = build_model(vehicle_from_preset('scale_model', 'coupled'))\n"
              "print(simulate(m, track_ramp(m, 0.2, 1.18, 2.0), 3.0, 0.05)"
              ".stats['model_code'])\n")
    env = dict(os.environ, **{codegen.CACHE_ENV: str(cache)})
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                         text=True, check=True, timeout=120)
    assert out.stdout.strip() == modelcode.COMPILED


def test_without_a_compiler_the_run_is_uncompiled_and_says_so(monkeypatch, tmp_path):
    monkeypatch.setenv(codegen.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(modelcode, "find_compiler", lambda: None)
    model = _model()
    res = simulate(model, _program(model), 1.0, 0.05)
    assert res.success and res.stats["model_code"] == modelcode.NO_COMPILER
    assert not list(tmp_path.iterdir())


def test_a_build_under_way_is_not_started_twice(monkeypatch, tmp_path):
    monkeypatch.setenv(codegen.CACHE_ENV, str(tmp_path))
    started = []
    monkeypatch.setattr(codegen.subprocess, "Popen", lambda *a, **k: started.append(a))
    for _ in range(2):  # two models: no status kept between them
        model = _model()
        res = simulate(model, _program(model), 1.0, 0.05)
        assert res.stats["model_code"] == modelcode.BUILDING
    assert len(started) == 1
    assert len(list(tmp_path.glob(".*.building"))) == 1


def test_radau_runs_uncompiled(built):
    _, model, _ = built
    res = simulate(model, _program(model), 1.0, 0.05, method="radau")
    assert res.stats["model_code"] == modelcode.RADAU


def test_with_background_builds_off_a_miss_starts_no_build(tmp_path, monkeypatch):
    monkeypatch.setenv(codegen.CACHE_ENV, str(tmp_path))
    monkeypatch.setenv(codegen.BACKGROUND_ENV, "0")
    model = _model()
    res = simulate(model, _program(model), 1.0, 0.05)
    assert res.success and res.stats["model_code"] == modelcode.NO_BACKGROUND
    time.sleep(1.0)
    assert not list(tmp_path.iterdir())  # no source written, no build started


def test_in_a_batch_a_miss_is_compiled_now_and_used(tmp_path, monkeypatch, built):
    """Build policy "now": the first run already uses the code (with builds off too)."""
    _, _, first = built
    monkeypatch.setenv(codegen.CACHE_ENV, str(tmp_path))
    monkeypatch.setenv(codegen.BACKGROUND_ENV, "0")
    model = _model()
    with codegen.policy_set("now"):
        res = simulate(model, _program(model), 3.0, 0.05)
    assert res.stats["model_code"] == modelcode.COMPILED and len(_libraries(tmp_path)) == 1
    assert np.array_equal(res["x_front"], first["x_front"])  # the same numbers
