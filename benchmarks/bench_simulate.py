"""Real-time factor of the simulator and the cost of one model evaluation.

Run: ``python benchmarks/bench_simulate.py``. For the Fig. 11 case (scale model,
3.6 deg/s, 15 s) and the Fig. 6 articulated case (full size, 4 deg/s, 10 s), samples
every 0.05 s, it prints the real-time factor (simulated s per wall s, one core) of

- ``cold``: the first ``simulate`` call on a built model (IDAS integrator built),
  at three IDAS tolerances (1e-10 is the default),
- ``warm``: later calls (integrator cached on the model), the whole call: integration,
  the Newton correction of the drivetrain unknowns and all outputs at every sample,
- ``integrate``: the IDAS integration alone within the warm call,

then the microseconds of one DAE evaluation and of one closed-model evaluation
(Newton solve of the differentials included). Best of 7 repeats (shared machine).
"""

import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from dynamics import build_model, vehicle_from_preset  # noqa: E402
from dynamics.programs import ramp_hold  # noqa: E402
from dynamics.simulate import simulate  # noqa: E402

GOAL = 500.0


def best_of(fn, repeats):
    best = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t0
        if best is None or dt < best[0]:
            best = (dt, out)
    return best


def main():
    cases = [("fig11 scale 3.6 deg/s 15 s", "scale_model", 0.2, 3.6, 15.0),
             ("fig6 full 4 deg/s 10 s", "full_size", 2.0, 4.0, 10.0)]
    print(f"{'case':28s} {'rtol':>6s} {'cold x':>8s} {'warm x':>8s} {'integrate x':>12s} "
          f"{'warm ms':>8s}  goal {GOAL:.0f}x (warm)")
    for label, preset, speed, rate, T in cases:
        for rtol, atol in ((1e-10, 1e-11), (1e-8, 1e-9), (1e-6, 1e-7)):
            m = build_model(vehicle_from_preset(preset, "articulated"))
            prog = ramp_hold(m, speed, np.deg2rad(rate))
            t0 = time.perf_counter()
            simulate(m, prog, T, 0.05, rtol=rtol, atol=atol)
            cold = time.perf_counter() - t0
            warm, res = best_of(lambda: simulate(m, prog, T, 0.05, rtol=rtol, atol=atol), 7)  # noqa: B023
            integ = min(simulate(m, prog, T, 0.05, rtol=rtol, atol=atol).stats["integrate_s"]
                        for _ in range(7))
            print(f"{label:28s} {rtol:6.0e} {T / cold:8.0f} {T / warm:8.0f} {T / integ:12.0f} "
                  f"{warm * 1e3:8.1f}  {'met' if T / warm >= GOAL else 'missed'}")
    m = build_model(vehicle_from_preset("full_size", "articulated"))
    x = np.array([0.0, 0, 0.1, 2.0, 0.01, 0.1, 0.2, 0.05])
    z = np.array(m.z_guess(x, m.default_inputs(2.0), m.p_value())).ravel()
    u, p = m.default_inputs(2.0), m.p_value()
    n = 2000
    X, Z, U, P = (np.tile(a.reshape(-1, 1), (1, n)) for a in (x, z, u, p))
    f = m.dae.map(n)
    t, _ = best_of(lambda: f(X, Z, U, P), 5)
    print(f"one DAE evaluation (mapped x{n}): {t / n * 1e6:.2f} us "
          f"({m.dae.n_instructions()} SX instructions)")
    fc = m.closed.map(n)
    t, _ = best_of(lambda: fc(X, U, P), 3)
    print(f"one closed-model evaluation incl. Newton solve (mapped x{n}): {t / n * 1e6:.1f} us")
    t, _ = best_of(lambda: m.dae(x, z, u, p), 200)
    print(f"one DAE call from Python (call overhead included): {t * 1e6:.1f} us")


if __name__ == "__main__":
    main()
