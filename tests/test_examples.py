"""Every example in examples/ runs end to end on small settings and writes its figures."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).parents[1] / "examples").glob("*.py"))


def test_there_are_examples():
    names = {p.stem for p in EXAMPLES}
    assert {"lane_change", "compare_layouts", "differential_study",
            "steering_response"} <= names


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.stem)
def test_example_runs_and_writes_its_figures(script, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(script), "--quick", "--out", str(out)],
                          capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    wrote = [Path(line.split(" ", 1)[1]) for line in proc.stdout.splitlines()
             if line.startswith("wrote ")]
    assert wrote, proc.stdout
    for f in wrote:
        assert f.exists() and f.stat().st_size > 10_000, f
