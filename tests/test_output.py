"""Output folders: whole or not at all; stale files of an earlier run removed, others kept."""

import pytest

from atvsteer.scenarios.errors import ScenarioError
from atvsteer.scenarios.output import MANIFEST, check_output_place, staged_output


def _run(out, files):
    with staged_output(out) as stage:
        for rel, text in files.items():
            (stage / rel).parent.mkdir(parents=True, exist_ok=True)
            (stage / rel).write_text(text)


def test_a_rerun_removes_only_its_own_stale_files(tmp_path):
    out = tmp_path / "results"
    _run(out, {"README.md": "full", "fig.png": "f", "ocp/a.png": "a", "ocp/summary.csv": "s"})
    (out / "notes.txt").write_text("mine")  # a file the tool did not write
    _run(out, {"README.md": "quick", "fig.png": "f2"})  # e.g. reproduce --quick
    names = sorted(str(p.relative_to(out)) for p in out.rglob("*"))
    assert names == sorted([MANIFEST, "README.md", "fig.png", "notes.txt"])
    assert (out / "README.md").read_text() == "quick"
    assert not (out / "ocp").exists()  # emptied sub-folder removed


@pytest.mark.parametrize("exc", [RuntimeError("solver crashed"), KeyboardInterrupt()])
def test_failure_or_interrupt_leaves_the_folder_as_it_was(tmp_path, exc):
    out = tmp_path / "out"
    _run(out, {"a.csv": "old"})
    before = sorted(p.name for p in out.iterdir())
    with pytest.raises(type(exc)):
        with staged_output(out) as stage:
            (stage / "a.csv").write_text("new")
            raise exc
    assert (out / "a.csv").read_text() == "old"
    assert sorted(p.name for p in out.iterdir()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging left


def test_new_nested_folder_is_made_at_commit_only(tmp_path):
    out = tmp_path / "a" / "b" / "c"
    with pytest.raises(ValueError):
        with staged_output(out) as stage:
            (stage / "x").write_text("1")
            raise ValueError
    assert list(tmp_path.iterdir()) == []
    _run(out, {"x": "1"})
    assert (out / "x").read_text() == "1"


@pytest.mark.parametrize("make,out,needle", [
    (None, "", "empty"),
    (None, "   ", "empty"),
    ("file", "f", "not a folder"),
    ("file", "f/below", "is a file"),
])
def test_bad_output_places(tmp_path, monkeypatch, make, out, needle):
    monkeypatch.chdir(tmp_path)
    if make == "file":
        (tmp_path / "f").write_text("x")
    with pytest.raises(ScenarioError, match=needle):
        check_output_place(out)


def test_a_table_cell_with_bars_keeps_its_columns():
    import re

    from atvsteer.scenarios.output import md_row

    row = md_row(["fig07", "max |F2 - F1|/G = 1.5e-10", "yes"])
    assert len(re.findall(r"(?<!\\)\|", row)) == 4  # three cells, four unescaped bars
    assert "\\|F2 - F1\\|" in row


# --- no output lands on an input (every command) ----------------------------------------

def _tree(root):
    """Every file under ``root`` with its bytes."""
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


#: Each command with the scenario it reads (the check is made before anything else, so
#: any text of the right kind serves; "replay" reads a run folder instead).
COMMANDS = ["simulate", "steady", "optimize", "compare", "linearize", "track", "mpc", "study"]


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("where,how", [("file", "is the file"), ("parent", "contains"),
                                       ("grandparent", "contains")])
def test_no_command_writes_over_its_scenario(tmp_path, capsys, command, where, how):
    from texts import SIM

    from atvsteer.scenarios.cli import main

    case = tmp_path / "cases"
    case.mkdir()
    scen = case / "s.toml"
    scen.write_text(SIM)
    out = {"file": scen, "parent": case, "grandparent": tmp_path}[where]
    before = _tree(tmp_path)
    code = main([command, str(scen), "--out", str(out)])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2, lines
    assert len(lines) == 1 and f"--out {out}: {how}" in lines[0], lines
    assert "reads" in lines[0]
    assert _tree(tmp_path) == before  # nothing written, nothing removed


@pytest.mark.parametrize("sub", ["", "replayed"])
def test_replay_never_writes_into_the_run_it_replays(tmp_path, capsys, sub):
    from atvsteer.scenarios.cli import main

    run = tmp_path / "run"
    run.mkdir()
    for name in ("solution.csv", "scenario.json", "baseline.csv", "path.png"):
        (run / name).write_text(name)
    before = _tree(tmp_path)
    out = run / sub if sub else run
    code = main(["replay", str(run), "--out", str(out)])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1, lines
    assert ("is the folder" if not sub else "lies inside the folder") in lines[0]
    assert _tree(tmp_path) == before


def test_a_study_never_writes_over_its_base(tmp_path, capsys):
    from texts import SIM

    from atvsteer.scenarios.cli import main

    bases = tmp_path / "bases"
    bases.mkdir()
    (bases / "base.toml").write_text(SIM)
    study = tmp_path / "study.toml"
    study.write_text('base = "bases/base.toml"\n[design]\nkind = "list"\n'
                     '[design.variables]\n"front.bias" = [0.0, 0.01]\n')
    before = _tree(tmp_path)
    code = main(["study", str(study), "--out", str(bases)])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1, lines
    assert "contains the file" in lines[0] and "base.toml" in lines[0]
    assert _tree(tmp_path) == before


def test_reproduce_never_writes_over_its_cases(capsys):
    from atvsteer.scenarios import paper
    from atvsteer.scenarios.cli import main

    before = _tree(paper.CASES)
    for out in (paper.CASES, paper.CASES.parent, paper.CASES / "sub"):
        code = main(["reproduce", "--out", str(out), "--quick"])
        lines = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and "that this command reads" in lines[0], lines
    assert _tree(paper.CASES) == before
    assert not (paper.CASES / "sub").exists()
