"""The reproduction on every core: the same bytes as one job after another; --only."""

import json

import pytest

from atvsteer.scenarios import reproduce
from atvsteer.scenarios.cli import main


def _tree(root):
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


@pytest.fixture
def small(monkeypatch):
    """``--quick`` without its tracking Monte Carlo: the paper's figures and the response."""
    jobs = reproduce.jobs_of
    monkeypatch.setattr(reproduce, "jobs_of", lambda section, quick=False: [
        j for j in jobs(section, quick) if j.section != "tracking"])


def test_the_pool_writes_the_bytes_one_process_writes(tmp_path, small):
    seen = []
    totals = set()
    reproduce.reproduce(tmp_path / "pool", quick=True, workers=2,
                        progress=lambda done, total, running: (seen.append((done, running)),
                                                              totals.add(total)))
    reproduce.reproduce(tmp_path / "one", quick=True, workers=1)
    pool, one = _tree(tmp_path / "pool"), _tree(tmp_path / "one")
    assert sorted(pool) == sorted(one)
    assert [f for f in pool if pool[f] != one[f]] == []
    assert "response/layouts.png" in pool and "fig06.png" in pool
    # progress: the cost done grows to the whole, naming the jobs under way
    dones = [d for d, _ in seen]
    assert dones == sorted(dones) and dones[0] == 0.0
    # and ends exactly at the whole, never past it (a bar past 100 %, a negative time left)
    (total,) = totals
    assert dones[-1] == total and max(dones) <= total
    assert all(r.startswith(("paper/", "response/")) for _, run in seen for r in run)
    assert seen[-1][1] == []


def test_every_section_is_one_marked_block(tmp_path, small):
    reproduce.reproduce(tmp_path / "r", quick=True, workers=1)
    text = (tmp_path / "r" / "README.md").read_text()
    blocks = reproduce._blocks_of(text)
    assert list(blocks) == ["paper", "response"]
    assert "".join(blocks.values()) == text


def test_only_remakes_one_section_and_keeps_the_rest(tmp_path, monkeypatch):
    """An earlier full reproduction (here stood in for by its files and README blocks):
    --only response rewrites the response files and block, and nothing else."""
    out = tmp_path / "results"
    (out / "ocp").mkdir(parents=True)
    (out / "response").mkdir()
    (out / "ocp" / "summary.csv").write_text("kept")
    (out / "fig06.png").write_text("kept")
    (out / "response" / "stale.csv").write_text("from the earlier run")
    blocks = {s: f"<!-- atvsteer:section {s} -->\nold {s}\n<!-- atvsteer:end {s} -->\n"
              for s in reproduce.section_names()}
    (out / "README.md").write_text("".join(blocks.values()))
    files = ["README.md", "fig06.png", "ocp/summary.csv", "response/stale.csv"]
    (out / ".atvsteer-files").write_text(json.dumps({"files": files}))
    reproduce.reproduce(out, only="response", workers=1)
    text = (out / "README.md").read_text()
    new = reproduce._blocks_of(text)
    assert list(new) == list(blocks)
    assert all(new[s] == blocks[s] for s in blocks if s != "response")
    assert "## Steering response" in new["response"]
    assert (out / "ocp" / "summary.csv").read_text() == "kept"
    assert (out / "fig06.png").read_text() == "kept"
    assert not (out / "response" / "stale.csv").exists()  # the earlier run's, not remade
    assert (out / "response" / "layouts.png").exists()
    manifest = json.loads((out / ".atvsteer-files").read_text())["files"]
    assert "ocp/summary.csv" in manifest and "response/layouts.png" in manifest


@pytest.mark.parametrize("readme,needle", [
    (None, "holds no earlier full reproduction"),
    ("<!-- atvsteer:section paper -->\nx\n<!-- atvsteer:end paper -->\n",
     "no block for 'ocp'"),
])
def test_only_needs_an_earlier_reproduction(tmp_path, capsys, readme, needle):
    out = tmp_path / "r"
    out.mkdir()
    if readme is not None:
        (out / "README.md").write_text(readme)
    before = _tree(out)
    code = main(["reproduce", "--out", str(out), "--only", "soil"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and needle in err[0], err
    assert _tree(out) == before


def test_only_names_a_section(tmp_path, capsys):
    code = main(["reproduce", "--out", str(tmp_path / "r"), "--only", "everything"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "allowed are paper, ocp" in err[0]


def test_every_job_has_a_measured_cost():
    keys = {j.key for s in reproduce.section_names() for j in reproduce.jobs_of(s)}
    assert keys == set(reproduce.COSTS), sorted(keys ^ set(reproduce.COSTS))
