"""The examples in examples/.

Each one is run end to end on small settings (``--quick``) by the documentation build,
whose gallery executes it as a script, and
``tests/test_docs.py::test_the_site_builds_without_a_warning`` checks the files its output
says it wrote; running them here as well would run each twice.
"""

from pathlib import Path

EXAMPLES = sorted((Path(__file__).parents[1] / "examples").glob("*.py"))


def test_there_are_examples():
    names = {p.stem for p in EXAMPLES}
    assert {"lane_change", "compare_layouts", "differential_study",
            "steering_response", "train", "side_slope", "estimation"} <= names

