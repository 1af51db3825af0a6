"""Output directories that appear whole or not at all."""

from __future__ import annotations

import contextlib
import json
import shutil
import tempfile
from pathlib import Path

from dynamics.io import to_jsonable

__all__ = ["staged_output", "write_json", "save_figure"]


@contextlib.contextmanager
def staged_output(out: str | Path):
    """Yield a staging folder; on success move its files into ``out``.

    Files are written beside ``out`` first, so an error (bad input, a crash) leaves no
    half-written directory behind. Existing files in ``out`` with the same names are
    replaced; other files there are left alone.
    """
    out = Path(out)
    parent = out.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=parent))
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    out.mkdir(parents=True, exist_ok=True)
    for item in sorted(stage.rglob("*")):
        rel = item.relative_to(stage)
        target = out / rel
        if item.is_dir():
            target.mkdir(parents=True, exist_ok=True)
        else:
            target.parent.mkdir(parents=True, exist_ok=True)
            item.replace(target)
    shutil.rmtree(stage, ignore_errors=True)


def write_json(path: Path, data: dict) -> None:
    """Write ``data`` as indented JSON; non-finite floats become null."""
    path.write_text(json.dumps(to_jsonable(data), indent=2, allow_nan=False) + "\n")


def save_figure(fig, path: Path) -> None:
    """Save a matplotlib figure as PNG (fixed metadata, so reruns give equal files)."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)
