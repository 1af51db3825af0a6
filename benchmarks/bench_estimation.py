"""Online estimation: the EKF's and the MHE's time per sample against the sample time.

The full-size lane change under MPC (rti mode, 40 intervals, sample 0.1 s) on the ice
patch of ``reproduce``'s estimation section (``studies/unknown_ground.py``, case
``scenarios/cases/estimation_lane_change.toml``), with each estimator: prints per
estimator its update's time (what runs between the measurement and the controls: the
EKF's correction, whose prediction and gain are prepared after the last controls went
out; the MHE's whole Gauss-Newton step) p50, p99 and max, the p99 of the update and its
preparation together over the sample time, the preparation's p99, the MPC's feedback
p99 (from the measurement to the controls, the estimator's update in it) and the slip
over the clairvoyant optimum. The estimators run on CasADi's virtual machine (the Radau
sample and its Jacobian are not compiled). Issue 36's goal: the feedback p99 below 2 ms.

Run: ``python benchmarks/bench_estimation.py [ground]`` (default ice).

``python benchmarks/bench_estimation.py mc [samples]``: the in-corridor share of fresh
Monte Carlo samples (issue 36: at least 99 % of 200 with estimation), by ``atvsteer
track`` on ``benchmarks/data/estimation_mc.toml`` (the lane change on the hidden ice
patch, each sample's terrain, masses, CG height and speed drawn around the preset) with
the EKF and, beside it, without ``[estimator]`` (the measurement as it is, no sprocket
sensors): the MPC strategy's violation rate, its p95 peak offset and mean slip.

The ratios are measured in one run on one machine; the machines are shared, so the
absolute times vary.
"""

import csv
import os
import sys
import tempfile
import time
import tomllib
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from atvsteer.scenarios.estimation import case_setup  # noqa: E402
from atvsteer.studies.unknown_ground import clairvoyant, run_estimator, slip_of  # noqa: E402

SAMPLE = 0.1


def main(ground: str = "ice") -> None:
    _, case = case_setup("estimation_lane_change")
    problem, best = clairvoyant(case, ground)
    ref = slip_of(best, problem)
    print(f"lane change on {ground}, MPC rti, sample {SAMPLE:g} s; clairvoyant optimum's "
          f"slip {ref:.0f} J")
    print(f"{'estimator':9s} {'p50 ms':>7s} {'p99 ms':>7s} {'max ms':>7s} {'p99/sample':>10s} "
          f"{'prep p99':>8s} {'MPC fb p99 ms':>13s} {'slip/clairv.':>12s} {'wall s':>7s}")
    for est in ("none", "observer", "ekf", "mhe"):
        t0 = time.perf_counter()
        res = run_estimator(case, ground, est)
        wall = time.perf_counter() - t0
        sm = res.driven.summary
        steps = res.driven.steps
        if "estimator_s" in steps[0]:
            # the update (on the way from the measurement to the controls) and its
            # preparation (after the controls), together the estimator's work per sample
            ts = np.array([r["estimator_s"] for r in steps[1:]])
            tp = np.array([r["estimator_prepare_s"] for r in steps[1:]])
            cells = (f"{np.percentile(ts, 50) * 1e3:7.1f} {np.percentile(ts, 99) * 1e3:7.1f} "
                     f"{ts.max() * 1e3:7.1f} {np.percentile(ts + tp, 99) / SAMPLE:10.2f} "
                     f"{np.percentile(tp, 99) * 1e3:8.1f}")
        else:
            cells = f"{'-':>7s} {'-':>7s} {'-':>7s} {'-':>10s} {'-':>8s}"
        print(f"{est:9s} {cells} {sm['feedback_p99_s'] * 1e3:13.1f} "
              f"{res.metrics['slip'] / ref:12.4f} {wall:7.1f}", flush=True)


MC_CASE = Path(__file__).resolve().parent / "data" / "estimation_mc.toml"
#: Worker processes of the Monte Carlo (its samples are independent; the shares do not
#: depend on it).
MC_WORKERS = min(2, os.cpu_count() or 1)


def monte_carlo(samples: int = 200) -> None:
    from atvsteer.scenarios.cli import main as cli

    text = MC_CASE.read_text().replace("samples = 200", f"samples = {samples}")
    # without the estimator: its table and the sprockets' sensors (only it reads them)
    est = text[text.index("\n[estimator]\n"):text.index("\n[disturbance]\n")]
    plain = text.replace(est, "").replace(", track_speed = 0.005, track_force = 100.0", "")
    assert tomllib.loads(plain).get("estimator") is None, "the table removed"
    assert "track_force" not in plain, "the sprocket noise removed"
    print(f"Monte Carlo, {samples} samples, lane change on a hidden ice patch, MPC rti")
    with tempfile.TemporaryDirectory() as tmp:
        for label, scen in (("EKF", text), ("none", plain)):
            src = Path(tmp) / f"{label}.toml"
            src.write_text(scen)
            t0 = time.perf_counter()
            code = cli(["track", str(src), "--out", str(Path(tmp) / label), "--quiet",
                        "--workers", str(MC_WORKERS)])
            wall = time.perf_counter() - t0
            rows = list(csv.DictReader(open(Path(tmp) / label / "robustness_summary.csv")))
            mpc = next(r for r in rows if r["strategy"] == "mpc")
            share = 1 - float(mpc["violation_rate"])
            goal = (f" (goal >= 99 %: {'met' if share >= 0.99 else 'MISSED'})"
                    if label == "EKF" else "")
            print(f"  {label:5s}: inside the corridor in {share:.1%} of {mpc['samples']} "
                  f"samples{goal}, p95 peak |e_y| "
                  f"{float(mpc['p95_max_abs_e_y_m']):.4f} m, mean slip "
                  f"{float(mpc['mean_slip_J']):.0f} J, not reaching the end "
                  f"{mpc['not_reached_end']}; exit {code}, {wall:.0f} s", flush=True)


if __name__ == "__main__":
    if sys.argv[1:2] == ["mc"]:
        monte_carlo(*(int(a) for a in sys.argv[2:3]))
    else:
        main(*sys.argv[1:2])
