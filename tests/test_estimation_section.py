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
