"""Model-predictive steering in real time: step times against the sample time.

The full-size lane change (articulated, 3.5 m over 30 m at 2 m/s, minimal slip), a
40-interval horizon, sample 0.1 s: the closed loop of ``closedloop.mpc.run_mpc`` on the plan
model (no disturbance) and on the disturbed plant of ``scenarios/cases/mpc_lane_change.toml``
(15 % heavier, a mu0 = 0.45 patch, measurement noise), in each mode. Prints per mode and
plant the step-time percentiles (the whole step: shift, parameters, solve, and in the
rti mode the next window's preparation), the ratio p99 / sample time, the feedback's
percentiles (from the measurement to the controls; the whole step in the converged
mode), iterations, fallbacks and recovered steps, and the slip over three optima:

- the nominal optimum (on the plan model);
- the optimum of a vehicle of the plant's mass (15 % heavier, no patch): the model's
  slip energy scales with the mass (the friction law is proportional to the load), so
  that optimum has 1.15 times the nominal slip;
- the clairvoyant optimum: the plant's mass on the plant's ground, the patch known to
  the optimiser (``Problem.patches``) and no noise. This is the slip an optimal steering
  of the disturbed plant reaches with the disturbance known in advance, the fair
  reference of "at most 10 % more slip" on a disturbed case.

Three cases: the lane change above, which the controllers were developed on, and an S-curve
they were not tuned on (``benchmarks/data/mpc_scurve.toml``: two opposite 30-degree turns
of 15 m radius, 12 % heavier, the centre of gravity 15 % higher, a mu0 = 0.5 patch in the
second turn, noise); and the lane change's disturbed case driven by the three-unit train
(``benchmarks/data/mpc_train_lane_change.toml``).

Run: ``python benchmarks/bench_mpc.py [intervals [mode ...]]``. Goals (issues 22 and 36):
``rti`` feedback p99 under 2 ms (ratio 0.02) and the whole step's p99 under 10 ms (ratio
0.1), no recovery solve beyond the sample; ``converged`` p99 under the sample time (ratio 1)
on one core.
The percentiles leave out the start-up solve (the first, cold), which is
``startup_s`` of the run's summary.
"""

import dataclasses
import os
import pathlib
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")

import atvsteer as atv  # noqa: E402
from atvsteer.closedloop.metrics import tracking_metrics  # noqa: E402
from atvsteer.closedloop.mpc import MpcOptions, run_mpc  # noqa: E402
from atvsteer.ocp.disturbance import Disturbance  # noqa: E402
from atvsteer.ocp.solver import run_metrics  # noqa: E402
from atvsteer.scenarios.mpc_run import load_mpc  # noqa: E402
from atvsteer.scenarios.paper import CASES  # noqa: E402

#: The cases: the plan, the plant and its disturbance (a patch, noise).
CASE = CASES / "mpc_lane_change.toml"
UNTUNED = pathlib.Path(__file__).parent / "data" / "mpc_scurve.toml"
TRAIN = pathlib.Path(__file__).parent / "data" / "mpc_train_lane_change.toml"


def main(intervals: int = 40) -> None:
    for case in (CASE, UNTUNED, TRAIN):
        bench_case(case, intervals)


def bench_case(case: pathlib.Path, intervals: int) -> None:
    job = load_mpc(case)
    pr, heavy = job.plan, job.truth
    v = pr.vehicle
    m = atv.build_model(v)
    nom = atv.solve(pr, job.transcription, model=m)
    s_nom = run_metrics(nom.resim, pr, v.total_weight)["slip"]
    best_heavy = atv.solve(heavy, job.transcription, model=m)
    s_heavy = run_metrics(best_heavy.resim, heavy, heavy.vehicle.total_weight)["slip"]
    dist = job.disturbance or Disturbance()
    ground = dataclasses.replace(heavy, patches=dist.patches)
    clair = atv.solve(ground, job.transcription, model=m)
    s_clair = run_metrics(clair.resim, ground, ground.vehicle.total_weight)["slip"]
    print(f"{job.scenario.name}, {intervals}-interval horizon, sample 0.1 s; nominal optimum slip "
          f"{s_nom:.0f} J; optimum at the plant's mass {s_heavy:.0f} J "
          f"({s_heavy / s_nom:.4f} of nominal); clairvoyant optimum (the plant's mass, the "
          f"patch known) {s_clair:.0f} J ({s_clair / s_nom:.4f} of nominal"
          f"{'' if clair.success else ', FAILED: ' + clair.summary.status})")
    print(f"{'mode':10s} {'plant':9s} {'p50 ms':>7s} {'p99 ms':>7s} {'max ms':>7s} "
          f"{'p99/sample':>10s} {'fb p50':>6s} {'fb p99':>6s} {'fb/sample':>9s} {'iter':>5s} "
          f"{'fallb':>5s} {'itert':>5s} {'recov':>5s} {'peak e_y':>8s} {'slip/nom':>8s} "
          f"{'slip/mass opt':>13s} {'slip/clairv.':>12s}")
    for mode in sys.argv[2:] or ("converged", "rti"):
        o = MpcOptions(mode=mode, intervals=intervals)
        for label, truth, d in (("nominal", pr, None), ("disturbed", heavy, dist)):
            r = run_mpc(pr, m, nom, o, truth=truth, disturbance=d)
            sm = r.summary
            met = tracking_metrics(r.run, truth)
            print(f"{mode:10s} {label:9s} {sm['step_p50_s'] * 1e3:7.1f} "
                  f"{sm['step_p99_s'] * 1e3:7.1f} {sm['step_max_s'] * 1e3:7.1f} "
                  f"{sm['step_p99_over_sample']:10.2f} {sm['feedback_p50_s'] * 1e3:6.1f} "
                  f"{sm['feedback_p99_s'] * 1e3:6.1f} "
                  f"{sm['feedback_p99_s'] / o.sample:9.4f} {sm['mean_iterations']:5.1f} "
                  f"{sm['fallbacks']:5d} {sm['iterated']:5d} {sm['recovered']:5d} "
                  f"{met['max_abs_e_y_m']:8.4f} "
                  f"{met['slip'] / s_nom:8.3f} "
                  f"{met['slip'] / (s_heavy if truth is heavy else s_nom):13.3f} "
                  f"{met['slip'] / (s_clair if truth is heavy else s_nom):12.3f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 40)
