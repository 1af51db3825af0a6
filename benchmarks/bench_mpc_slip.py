"""Where the MPC's extra slip comes from: one disturbance at a time.

The case of ``benchmarks/bench_mpc.py`` (full-size lane change, minimal slip, a
40-interval horizon, sample 0.1 s, the converged mode; the plan model is the preset),
without the observer (``measurement_gain = 1``), driven on plants that differ from the
plan model by one disturbance at a time: 15 % more mass, a mu0 = 0.45 patch from 8 to
16 m (unknown to the MPC), measurement noise (e_y 5 mm, e_psi 2 mrad), and all three;
then the noisy plants and the mismatched one without noise again with the MPC's
fixed-gain observer (``MpcOptions.measurement_gain`` of :data:`GAINS`). Each run's slip
is divided by the clairvoyant optimum of its plant: the optimum of the plant's vehicle
on the plant's ground, the patch known to the optimiser (``Problem.patches``), no noise
(noise is no property of the vehicle; its optimum is the plant's without it).

Run: ``python benchmarks/bench_mpc_slip.py [intervals]``. Goal (issue 22): at most 1.10
on the disturbed case (all three).
"""

import dataclasses
import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")

import atvsteer as atv  # noqa: E402
from atvsteer.closedloop.metrics import tracking_metrics  # noqa: E402
from atvsteer.closedloop.mpc import MpcOptions, run_mpc  # noqa: E402
from atvsteer.ocp.disturbance import Disturbance  # noqa: E402
from atvsteer.ocp.solver import run_metrics  # noqa: E402
from atvsteer.scenarios.mpc_run import load_mpc  # noqa: E402
from atvsteer.scenarios.paper import CASES  # noqa: E402

#: Measurement gains tried besides 1 (no observer; MpcOptions.measurement_gain, whose
#: default is 0.5).
GAINS = (0.5, 0.3)


def main(intervals: int = 40) -> None:
    job = load_mpc(CASES / "mpc_lane_change.toml")  # bench_mpc.py's case
    pr, heavy = job.plan, job.truth
    assert job.disturbance is not None, "the case has a disturbance"
    patch, noise = job.disturbance.patches[0], job.disturbance.noise
    m = atv.build_model(pr.vehicle)
    nom = atv.solve(pr, job.transcription, model=m)
    cases = (("plan model", pr, ()), ("15 % heavier", heavy, ()),
             ("the patch", pr, (patch,)), ("heavier and the patch", heavy, (patch,)),
             ("noise", pr, ()), ("all three", heavy, (patch,)))
    optimum = {}
    print(f"lane change, {intervals}-interval horizon, converged MPC; slip over the "
          "clairvoyant optimum of each plant")
    runs = [(label, truth, ground, 1.0) for label, truth, ground in cases]
    # the noisy plants again, the MPC's measurement pulled towards its prediction, and the
    # mismatched plant without noise (where the observer can only lag)
    runs += [(label, truth, ground, g) for g in GAINS for label, truth, ground in cases
             if label in ("heavier and the patch", "noise", "all three")]
    for label, truth, ground, gain in runs:
        key = (truth is heavy, bool(ground))
        if key not in optimum:
            q = dataclasses.replace(truth, patches=ground)
            best = atv.solve(q, job.transcription, model=m)
            optimum[key] = run_metrics(best.resim, q, q.vehicle.total_weight)["slip"]
        noisy = label in ("noise", "all three")
        d = Disturbance(ground, noise if noisy else {}, seed=0)
        r = run_mpc(pr, m, nom, MpcOptions(mode="converged", intervals=intervals,
                                           measurement_gain=gain),
                    truth=truth, disturbance=d)
        met = tracking_metrics(r.run, truth)
        name = f"{label}, gain {gain:g}"
        print(f"{name:32s} peak |e_y| {met['max_abs_e_y_m']:.4f} m, slip {met['slip']:.0f} J"
              f" / optimum {optimum[key]:.0f} J = {met['slip'] / optimum[key]:.3f}", flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 40)
