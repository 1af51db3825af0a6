"""Real-time factor of the simulator and the cost of one model evaluation.

Run: ``python benchmarks/bench_simulate.py``. For the Fig. 11 case (scale model,
3.6 deg/s, 15 s) and the Fig. 6 articulated case (full size, 4 deg/s, 10 s), samples
every 0.05 s, IDAS at the default tolerances (rtol 1e-10, atol 1e-11), it prints the
real-time factor (simulated s per wall s, one core) of

- ``empty``: the first ``simulate`` call with an empty cache of compiled model code
  (integrator built, the code's C source written and its build started in the
  background; the run itself uncompiled),
- ``cold``: the first call on a new model once the compiled code is in the cache
  (integrator built on the loaded library),
- ``warm``: later calls, the whole call (integration, the Newton correction of the
  drivetrain unknowns and all outputs at every sample), compiled, and uncompiled
  (``compile=False``); goal: the compiled warm call of Fig. 11 at least 2,000 times
  real time,
- ``integrate``: the IDAS integration alone within the warm compiled call,

and checks that the compiled and uncompiled runs agree to the last bit. Then the
microseconds of one DAE evaluation and of one closed-model evaluation (Newton solve of
the differentials included). Best of 7 repeats (shared machine). The cache is a
temporary folder, so the user's cache is neither read nor filled.
"""

import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from atvsteer.dynamics import build_model, codegen, modelcode, vehicle_from_preset  # noqa: E402
from atvsteer.dynamics.programs import ramp_hold  # noqa: E402
from atvsteer.dynamics.simulate import simulate  # noqa: E402

GOAL = 2000.0


def best_of(fn, repeats):
    best = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t0
        if best is None or dt < best[0]:
            best = (dt, out)
    return best


def _wait_for_library(cache: Path, before: set) -> float:
    t0 = time.perf_counter()
    while True:
        new = set(cache.glob(f"{modelcode.PREFIX}_*{codegen.OPT_LEVEL}.so")) - before
        if new:
            return time.perf_counter() - t0
        time.sleep(0.1)


def main():
    cases = [("fig11 scale 3.6 deg/s 15 s", "scale_model", 0.2, 3.6, 15.0, GOAL),
             ("fig6 full 4 deg/s 10 s", "full_size", 2.0, 4.0, 10.0, None)]
    print(f"{'case':28s} {'empty x':>8s} {'cold x':>8s} {'warm x':>8s} {'uncomp. x':>10s} "
          f"{'integrate x':>12s} {'warm ms':>8s}  goal: Fig. 11 warm {GOAL:.0f}x")
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp)
        os.environ[codegen.CACHE_ENV] = tmp
        for label, preset, speed, rate, T, goal in cases:
            vehicle = vehicle_from_preset(preset, "articulated")
            m = build_model(vehicle)
            prog = ramp_hold(m, speed, np.deg2rad(rate))
            before = set(cache.glob("*.so"))
            t0 = time.perf_counter()
            r0 = simulate(m, prog, T, 0.05)
            empty = time.perf_counter() - t0
            built = r0.stats["model_code"] == modelcode.BUILDING  # else: same structure
            waited = _wait_for_library(cache, before) if built else 0.0
            m = build_model(vehicle)
            t0 = time.perf_counter()
            r1 = simulate(m, prog, T, 0.05)
            cold = time.perf_counter() - t0
            assert r1.stats["model_code"] == modelcode.COMPILED, r1.stats["model_code"]
            warm, res = best_of(lambda: simulate(m, prog, T, 0.05), 7)  # noqa: B023
            integ = min(simulate(m, prog, T, 0.05).stats["integrate_s"] for _ in range(7))
            plain_warm, plain = best_of(
                lambda: simulate(m, prog, T, 0.05, compile=False), 7)  # noqa: B023
            same = all(np.array_equal(res[n], plain[n]) for n in plain.names)
            empty_x = f"{T / empty:8.0f}" if built else f"{'(hit)':>8s}"
            note = (f"library built {waited:.1f} s after the first call" if built else
                    "the library of the case above serves (same structure)")
            print(f"{label:28s} {empty_x} {T / cold:8.0f} {T / warm:8.0f} "
                  f"{T / plain_warm:10.0f} {T / integ:12.0f} {warm * 1e3:8.2f}  "
                  f"{'' if goal is None else ('met; ' if T / warm >= goal else 'MISSED; ')}"
                  f"compiled = uncompiled to the "
                  f"last bit: {same}; {note}")
    m = build_model(vehicle_from_preset("full_size", "articulated"))
    x = np.array([0.0, 0, 0.1, 2.0, 0.01, 0.1, 0.2, 0.05])
    z = np.array(m.z_guess(x, m.default_inputs(2.0), m.p_value())).ravel()
    u, p = m.default_inputs(2.0), m.p_value()
    n = 2000
    X, Z, U, P = (np.tile(a.reshape(-1, 1), (1, n)) for a in (x, z, u, p))
    f = m.dae.map(n)
    t, _ = best_of(lambda: f(X, Z, U, P), 5)
    print(f"one DAE evaluation, CasADi's virtual machine (mapped x{n}): {t / n * 1e6:.2f} us "
          f"({m.dae.n_instructions()} SX instructions)")
    fc = m.closed.map(n)
    t, _ = best_of(lambda: fc(X, U, P), 3)
    print(f"one closed-model evaluation incl. Newton solve (mapped x{n}): {t / n * 1e6:.1f} us")
    t, _ = best_of(lambda: m.dae(x, z, u, p), 200)
    print(f"one DAE call from Python (call overhead included): {t * 1e6:.1f} us")


if __name__ == "__main__":
    main()
