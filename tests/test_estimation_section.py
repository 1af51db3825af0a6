"""The estimation section of reproduce (scenarios/estimation.py): its jobs and claims."""

from atvsteer.scenarios import estimation
from atvsteer.studies.unknown_ground import DISTURBANCES, ESTIMATORS


def _rows(ratio=1.03, settled=2.0, inside=True):
    rows = []
    for case in estimation.CASES:
        for ground in DISTURBANCES:
            for est in ESTIMATORS:
                rows.append({"case": case, "ground": ground, "estimator": est,
                             "slip_over_clairvoyant": ratio if est in ("ekf", "mhe") else 1.2,
                             "in_corridor": inside, "max_abs_e_y_m": 0.09,
                             "settled_m_first_change": settled if ground != "payload"
                             else None})
    return rows


def test_every_case_ground_and_estimator_is_a_job():
    names = estimation.job_names()
    assert names[0] == "observability"
    n = len(estimation.CASES) * len(DISTURBANCES)
    assert len(names) == 1 + n * (1 + len(ESTIMATORS))
    assert sum(x.endswith("/clairvoyant") for x in names) == n


def test_claims_read_the_rows():
    claims = estimation.estimation_claims({"rows": _rows()})
    assert [c["holds"] for c in claims] == [True, True, True, True, True]
    assert "6 of 6" in claims[0]["measured"]
    worse = estimation.estimation_claims({"rows": _rows(ratio=1.07, settled=None)})
    assert [c["holds"] for c in worse] == [False, False, True, False, False]
    assert "never" in worse[3]["measured"]
    late = estimation.estimation_claims({"rows": _rows(settled=6.0, inside=False)})
    assert [c["holds"] for c in late][2:] == [False, False, False]


def test_the_report_states_every_run_and_the_effective_friction():
    rows = _rows()
    for r in rows:
        r["slip_J"] = 100.0
    pieces = {}
    for r in rows:
        est = [{"s": s, "est_terrain.mu0": 0.7 - 0.01 * s, "est_terrain.mu0_sd": 0.05,
                "true_terrain.mu0": 0.7} for s in range(5)] if r["estimator"] == "ekf" \
            else None
        pieces[(r["case"], r["ground"], r["estimator"])] = {**r, "estimates": est}
    obs = [{"operating_point": lab, "estimated": " + ".join(ps), "parameter": n,
            "observable": True, "sd_share_after_s": 0.1, "prior_share": 0.3, "after_s": 2.5}
           for lab, _ in estimation.OPERATING_POINTS for ps in estimation.OBSERVABILITY_SETS
           for n in ps]
    text = estimation.estimation_report({"rows": rows, "pieces": pieces,
                                         "observability": obs})
    assert text.count("| lane_change |") == len(DISTURBANCES)
    assert "mu0 settles at lane_change 0.660 +- 0.050, turn90 0.660 +- 0.050" in text
    assert "With the payload it reads lane_change 0.660" in text
    assert "rank, sd 0.100" in text
