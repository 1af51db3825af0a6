"""Scenario texts shared by the command-line tests (imported by the test modules)."""

#: A short articulated simulation (scale model).
SIM = """
layout = "articulated"
preset = "scale_model"
duration = 2.0
speed = 0.2
sample_dt = 0.05
[steering]
rate = 3.6
"""


def vehicle_only(text: str) -> str:
    """``text`` without its simulation keys (duration, sample_dt, ``[steering]``): the head
    of a steady, linearize or optimize scenario, which refuse keys they do not read."""
    keep = []
    skip = False
    for line in text.splitlines():
        if line.startswith("["):
            skip = line.strip() == "[steering]"
        if skip or line.startswith(("duration", "sample_dt")):
            continue
        keep.append(line)
    return "\n".join(keep) + "\n"


def ocp_lane_change(intervals: int = 30) -> str:
    """The full-size lane change (3.5 m over 30 m) with ``intervals`` intervals."""
    return f"""
layout = "articulated"
preset = "full_size"
speed = 2.0
[path]
kind = "lane_change"
offset = 3.5
length = 30.0
[ocp]
objective = "slip"
intervals = {intervals}
"""
