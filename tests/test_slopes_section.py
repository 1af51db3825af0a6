"""The slopes section of reproduce (scenarios/slopes.py): its claims."""

from atvsteer.scenarios import slopes
from atvsteer.studies.sideslope import LAYOUTS, TERRAINS


def test_claims_read_the_rows():
    rows = []
    for terrain in TERRAINS:
        for layout in LAYOUTS:
            for kind, drop in (("straight", 0.0), ("uphill", 0.1), ("downhill", 0.05)):
                rows.append({"terrain": terrain, "layout": layout, "maneuver": kind,
                             "limit_deg": 30.0 - 10 * drop, "stopped_by": "slides",
                             "min_liftoff_margin_gep": 0.7 - drop * (
                                 2 if layout == "articulated" else 1)})
    claims = slopes.slope_claims(rows)
    assert [c["holds"] for c in claims] == [True, True, True, True, True]
    rows[1]["min_liftoff_margin_gep"] = 0.75  # articulated, hard, uphill: above straight
    assert not slopes.slope_claims(rows)[0]["holds"]
