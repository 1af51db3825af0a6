"""Output folders that appear whole or not at all.

A command checks its output place before any work (:func:`check_output_place`), writes
into a hidden staging folder beside it, and moves the files into place only when the
run has finished (:func:`staged_output`). A run that fails with an exception, or is
interrupted, removes its staging folder and leaves the output folder as it was.

Every output folder records the files it got in ``.atvsteer-files``; the next run into
the same folder removes the files of that list that it does not write again (so a
``reproduce --quick`` over a full ``results/`` leaves no figure its report no longer
describes), and never touches a file it did not write itself.

No output lands on an input: every file or folder a command reads is noted
(:func:`note_input`: the command line's positional argument, every TOML file read,
replay's run folder, reproduce's cases), and :func:`check_output_place` refuses an
``--out`` that equals, contains or lies inside one of them, at the start of the
command and again when the output is written (:func:`staged_output`).
"""

from __future__ import annotations

import contextlib
import contextvars
import json
import math
import os
import shutil
import signal
import tempfile
from collections.abc import Callable
from pathlib import Path

from atvsteer.dynamics.interrupt import check
from atvsteer.dynamics.io import save_figure, to_jsonable

from .errors import ScenarioError

__all__ = ["check_output_place", "staged_output", "write_json", "save_figure", "md_row", "MANIFEST",
           "write_failed_plan", "note_input", "input_scope", "noted_inputs", "metric_cell",
           "zero_by_construction"]

#: The list of files an output folder got from its last run.
MANIFEST = ".atvsteer-files"


#: The files and folders this command has read so far (absolute, symbolic links resolved).
_INPUTS: contextvars.ContextVar[tuple[Path, ...]] = contextvars.ContextVar(
    "atvsteer_inputs", default=())


def note_input(path) -> None:
    """Record that the running command reads ``path`` (a file or a folder)."""
    if path is None or not str(path).strip():
        return
    p = Path(path).resolve()
    if p not in _INPUTS.get():
        _INPUTS.set((*_INPUTS.get(), p))


def noted_inputs() -> tuple[Path, ...]:
    """What :func:`note_input` recorded in this scope."""
    return _INPUTS.get()


@contextlib.contextmanager
def input_scope():
    """A fresh record of inputs for one command (the command line opens one per call)."""
    token = _INPUTS.set(())
    try:
        yield
    finally:
        _INPUTS.reset(token)


def _refuse_over_inputs(out: str, path: Path) -> None:
    """``--out`` must not equal, contain or lie inside anything the command reads."""
    target = path.resolve()
    for inp in _INPUTS.get():
        if target == inp:
            how = "is"
        elif target in inp.parents:
            how = "contains"
        elif inp in target.parents:
            how = "lies inside"
        else:
            continue
        kind = "folder" if inp.is_dir() else "file"
        raise ScenarioError(f"--out {out}: {how} the {kind} {inp} that this command reads; "
                            "give an output folder apart from its inputs")


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists():
        if p.parent == p:
            break
        p = p.parent
    return p


def check_output_place(out) -> Path:
    """Check that ``out`` can become an output folder; return it as a Path.

    Raises
    ------
    ScenarioError
        ``--out`` is empty, names an existing file, sits below a file, is in a place
        where no folder can be made (a trial folder is made and removed), or equals,
        contains or lies inside a file or folder the command reads (:func:`note_input`).
    """
    if out is None or not str(out).strip():
        raise ScenarioError("--out: empty; give the output folder's path")
    path = Path(out)
    _refuse_over_inputs(str(out), path)
    if path.exists() and not path.is_dir():
        raise ScenarioError(f"--out {out}: exists and is not a folder")
    base = _nearest_existing(path.absolute().parent)
    if not base.is_dir():
        raise ScenarioError(f"--out {out}: {base} is a file, not a folder")
    try:
        trial = tempfile.mkdtemp(prefix=".atvsteer-check.", dir=base)
        os.rmdir(trial)
    except OSError as err:
        raise ScenarioError(f"--out {out}: cannot write in {base} ({err.strerror})") from None
    return path


def _read_manifest(out: Path) -> list[str]:
    try:
        data = json.loads((out / MANIFEST).read_text())
        return [str(f) for f in data.get("files", [])]
    except (OSError, ValueError, AttributeError):
        return []


@contextlib.contextmanager
def staged_output(out: str | Path, owns: Callable[[str], bool] | None = None):
    """Yield a staging folder; when the block ends without error, move its files to ``out``.

    Files are written into a hidden folder in the nearest existing ancestor of ``out``
    first, so an error, a failed check or a Ctrl-C leaves no half-written output and no
    staging folder behind. Files in ``out`` with the same names are replaced; files that
    the previous run recorded in :data:`MANIFEST` and this one does not write are
    removed; other files are left alone.

    ``owns(rel)``, if given, says which files (paths relative to ``out``) this run
    remakes (``reproduce --only``): staged files it does not own are not moved, and the
    earlier run's files it does not own stay, in the manifest too.
    """
    out = check_output_place(out)
    base = _nearest_existing(out.absolute().parent)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name or 'out'}.", dir=base))
    try:
        yield stage
        check()  # a Ctrl-C that a solver swallowed in the block: do not commit
        _commit(stage, out, owns)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _commit(stage: Path, out: Path, owns: Callable[[str], bool] | None = None) -> None:
    """Move the staged files into ``out`` (SIGINT held off meanwhile)."""
    files = sorted(str(p.relative_to(stage)) for p in stage.rglob("*") if p.is_file())
    if owns is not None:
        files = [f for f in files if owns(f)]
    blocked = hasattr(signal, "pthread_sigmask")
    if blocked:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        out.mkdir(parents=True, exist_ok=True)
        old = _read_manifest(out)
        for rel in files:
            target = out / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            (stage / rel).replace(target)
        keep = set(files)
        kept = [] if owns is None else [r for r in old if not owns(r) and (out / r).is_file()]
        keep |= set(kept)
        for rel in old:
            target = out / rel
            if rel not in keep and ".." not in Path(rel).parts and target.is_file():
                target.unlink()
                with contextlib.suppress(OSError):  # an emptied sub-folder goes too
                    if target.parent != out and not any(target.parent.iterdir()):
                        target.parent.rmdir()
        (out / MANIFEST).write_text(json.dumps({"files": sorted({*files, *kept})}, indent=1)
                                    + "\n")
    finally:
        if blocked:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})


def write_json(path: Path, data: dict) -> None:
    """Write ``data`` as indented JSON; non-finite floats become null."""
    path.write_text(json.dumps(to_jsonable(data), indent=2, allow_nan=False) + "\n")


def write_failed_plan(out_dir, name: str, optimal, head: dict, what: str) -> int:
    """A plan that failed: its diagnostics written, one error line; returns exit status 1.

    ``optimal``: the failed :class:`~atvsteer.ocp.solver.OcpResult` (written to
    ``optimal/``); ``head``: the summary's first keys; ``what``: what is not done without
    the plan (``"no profile to track"``). The commands that plan first (``track``,
    ``mpc``) end this way.
    """
    import sys

    with staged_output(out_dir) as out:
        (out / "optimal").mkdir()
        optimal.save(out / "optimal")
        write_json(out / "summary.json", {**head, "success": False,
                                          "status": optimal.summary["status"]})
    sm = optimal.summary
    print(f"error: {name}: the planning solve failed ({sm['status']}; solver status "
          f"{sm['solver_status']}, {sm['iterations']} iterations): {what}; diagnostics "
          f"written to {out_dir}", file=sys.stderr)
    return 1


def zero_by_construction(value: float, words: str = "0") -> str:
    """A quantity the drivetrain's equations fix at zero, as the reports state it.

    Within :data:`~atvsteer.dynamics.model.DRIVETRAIN_TOLERANCE` of zero it is ``words``
    (its round-off differs between machines and means nothing); beyond, the number.
    """
    from atvsteer.dynamics.model import DRIVETRAIN_TOLERANCE

    return words if abs(value) <= DRIVETRAIN_TOLERANCE else f"{value:.2e}"


def metric_cell(value, fixed: bool = False, digits: int = 4) -> str:
    """A comparison table's cell: ``digits`` significant digits, ``n/a`` for no number.

    ``fixed``: a metric the layout fixes by construction (an open differential's
    |F2 - F1|/G): "0 (fixed)" within the drivetrain's tolerance of zero, else the number
    with "(fixed)".
    """
    from atvsteer.dynamics.model import DRIVETRAIN_TOLERANCE

    if value is None or not math.isfinite(value):
        return "n/a"
    if fixed:
        shown = "0" if abs(value) <= DRIVETRAIN_TOLERANCE else f"{value:.{digits}g}"
        return f"{shown} (fixed)"
    return f"{value:.{digits}g}"


def md_row(cells) -> str:
    """One row of a Markdown table; a ``|`` inside a cell (``|F2 - F1|``) is escaped."""
    return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"
